"""``zswarm containers``: build the images with podman, run the swarm as containers, check it, remove it all."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from zswarm.runtime.arguments import OUT_FOLDER

HELP = "build zswarm's images with podman, run the swarm as one container per agent, check it (make containers)"
EXTRAS = ("sim", "viz")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=OUT_FOLDER, default=Path("results") / "containers",
                        help="results folder (default results/containers)")
    parser.add_argument("--cache", type=OUT_FOLDER, default=Path.home() / ".cache" / "zswarm" / "containers",
                        help="podman's storage for the run and the Debian base tarball (default ~/.cache/zswarm/"
                             "containers)")
    parser.add_argument("--keep-images", action="store_true", help="leave the images built (default: removed)")


def _image_checks(podman: Any, sizes: dict[str, int]) -> list[Any]:
    from zswarm.analysis.hil import Check
    from zswarm.deploy.containers.podman import AGENT_IMAGE, FULL_IMAGE

    out = []
    for image in (AGENT_IMAGE, FULL_IMAGE):
        user = podman("image", "inspect", image, "--format", "{{.Config.User}}").stdout.strip()
        probe = podman("image", "inspect", image, "--format", "{{json .HealthCheck}}").stdout.strip()
        out.append(Check(f"{image}: non-root, a HEALTHCHECK", user == "zswarm" and "zswarm-healthy" in probe,
                         f"user {user!r}, {sizes[image] / 1e6:.0f} MB, healthcheck {probe[:80]}"))
    extras = podman("run", "--rm", "--network", "none", "--entrypoint", "python3", AGENT_IMAGE, "-c",
                    "import importlib.util as u, zswarm.agent.process; "
                    "print(','.join(m for m in ('pymunk', 'matplotlib', 'scipy') if u.find_spec(m)))").stdout.strip()
    out.append(Check("the agent's image is the base install", extras == "",
                     f"agent process importable; extras present: {extras or 'none'}"))
    return out


def run(args: argparse.Namespace) -> int:
    from zswarm.analysis.containers import compose_check, evaluate
    from zswarm.analysis.hil import Check
    from zswarm.deploy.containers import podman as c
    from zswarm.deploy.containers.run import run_compose, run_pod
    from zswarm.errors import ZswarmError
    from zswarm.results.replot import plot_results
    from zswarm.sim_bridge.truth import read_truth

    c.ensure_packages()
    reason = c.unavailable_reason()
    if reason is not None:
        raise c.ContainerError(f"make containers cannot run here: {reason}")
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    podman = c.Podman(args.cache.resolve())
    start = time.monotonic()
    ours = [c.AGENT_IMAGE, c.FULL_IMAGE, c.PAUSE, c.BASE]
    try:
        wheels = c.wheelhouse(c.REPO / "build" / "containers" / "wheels", c.REPO / ".venv" / "wheels")
        sizes = c.build_images(podman, wheels)
        checks = _image_checks(podman, sizes)
        facts = run_pod(podman, out)
        summary = plot_results(out / "results")
        checks += evaluate(out / "results", facts, summary, read_truth(out / "results"))
        composed = run_compose(podman, out)
        checks.append(compose_check(out / "compose-results", plot_results(out / "compose-results"),
                                    composed["until"]))
    finally:
        left = [line for line in podman("ps", "--all", "--format", "{{.Names}}", check=False).stdout.split() if line]
        left += [f"volume {v}" for v in podman("volume", "ls", "--quiet", check=False).stdout.split()]
        left += [f"network {n}" for n in podman("network", "ls", "--format", "{{.Name}}", check=False).stdout.split()
                 if n != "podman"]  # (podman's own default network)
        if not args.keep_images:
            podman("rmi", "--force", "--ignore", *ours, check=False)
            podman("image", "prune", "--force", check=False)
    images_left = [i for i in ours if podman.exists(i)] if not args.keep_images else []
    checks.append(Check("everything the run made is removed", not left and not images_left,
                        f"containers, volumes, networks left: {left or 'none'}; images left: {images_left or 'none'}"))
    report = {"passed": all(x.ok for x in checks), "sizes": sizes, "steps_s": podman.steps,
              "wall_s": time.monotonic() - start, "checks": [vars(x) for x in checks]}
    (out / "containers.json").write_text(json.dumps(report, indent=1, default=str) + "\n", encoding="utf-8")
    for x in checks:
        print(x.line())
    print("zswarm containers: " + ", ".join(f"{k} {v:.0f} s" for k, v in podman.steps.items()))
    failed = [x.name for x in checks if not x.ok]
    print(f"zswarm containers: {len(checks) - len(failed)} of {len(checks)} checks passed; "
          f"report {out / 'containers.json'}")
    if failed:
        raise ZswarmError(f"{len(failed)} container checks failed: {', '.join(failed)}")
    return 0
