"""Upstream mass-interaction scenes (smoke, boats, vehicles, a digging
tool, a creature, rain), stepped from Python, their masses as markers to
coat::

    scene = phyxel.upstream.Scene("smoke")
    sim = phyxel.Simulation(phyxel.Model.preset(scene.pairing))
    for _ in range(100):
        scene.advance_to(sim.time)
        sim.step(10, markers=scene.markers())
"""

from ._phyxel import Scene, scenes

__all__ = ["Scene", "scenes"]
