"""Console entry points of lf_sim (`lf_nav.entry.run`: quiet on a Ctrl-C while importing)."""

from __future__ import annotations

from lf_nav.entry import run

__all__ = ["simulator", "mocap", "sensor", "recorder", "replay", "analyze", "experiment",
           "composed", "foxglove"]


def simulator() -> int:
    return run("lf_sim.nodes.simulator")


def mocap() -> int:
    return run("lf_sim.nodes.mocap")


def sensor() -> int:
    return run("lf_sim.nodes.sensor")


def recorder() -> int:
    return run("lf_sim.nodes.recorder")


def replay() -> int:
    return run("lf_sim.nodes.replay")


def analyze() -> int:
    return run("lf_sim.nodes.analyze")


def experiment() -> int:
    return run("lf_sim.experiment")


def composed() -> int:
    return run("lf_sim.nodes.composed")


def foxglove() -> int:
    return run("lf_sim.nodes.foxglove_bridge")
