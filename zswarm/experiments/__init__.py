"""Latency/dropout sweeps: specs, the serial runner, reports."""
