"""``zswarm hil``: the vcan hardware-in-the-loop run (:mod:`.run`) and the QEMU VM it runs in where the kernel has
no CAN (:mod:`.vm`, its ``/init`` in ``vm_init.sh``); docs/hil.md."""
