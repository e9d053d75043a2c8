"""The ViZDoom scenarios registered as ``SEMI/<Name>-VizDoom-AV-v0`` and their start variants.

Each :class:`Scenario` names a ``.cfg`` bundled with ViZDoom (``vizdoom.scenarios_path``) and
describes its reward and episode end as its ``.cfg`` and ACS script define them; the buttons
(hence the actions) are read from the ``.cfg`` when the env is built.

``my_way_home`` has the start variants of Pathak et al. (2017), "Curiosity-driven Exploration by
Self-supervised Prediction": ``dense`` is the scenario itself (its ACS ``ENTER`` script moves the
player to one of 17 map spots drawn at random, spots 10 to 26, in rooms and corridors spread over
the map), ``sparse`` and ``very_sparse`` always start at one far spot. The map spots and the goal
(the green armour at (1040, -352)) are read from the scenario's ``TEXTMAP``; by shortest path
along the rooms and corridors (spot to spot) the goal is about 1,440 map units from spot 10 and
1,750 from spot 15, the farthest spot, against 180 to 1,750 for the dense starts:

=============== ======================================== ======================================
start           where the player starts                  path to the goal
=============== ======================================== ======================================
``dense``       one of spots 10-26, drawn per episode    180 to 1,750 units
``sparse``      spot 10 (240, -176): the west room, the  about 1,440 units (0.82 of very sparse;
                map's own player start                   the paper's are 270 and 350 steps)
``very_sparse`` spot 15 (544, -672): the end of the      about 1,750 units, the farthest spot
                south-west corridor
=============== ======================================== ======================================

The paper used its own modified map files; these two spots follow its description (a fixed start
far from the goal, the very sparse one farther) on the map ViZDoom ships, not its exact files.

Example:
    >>> sorted(SCENARIOS)
    ['BasicAudio', 'DeadlyCorridor', 'DefendTheCenter', 'HealthGathering', 'MyWayHome']
    >>> SCENARIOS["MyWayHome"].config, sorted(SCENARIOS["MyWayHome"].starts)
    ('my_way_home', ['dense', 'sparse', 'very_sparse'])
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["MY_WAY_HOME_STARTS", "SCENARIOS", "Scenario"]

#: ``my_way_home`` start variant -> fixed ``(x, y)`` map position, or None for the scenario's own
#: random spawn.
MY_WAY_HOME_STARTS: dict[str, tuple[int, int] | None] = {
    "dense": None,
    "sparse": (240, -176),
    "very_sparse": (544, -672),
}


@dataclass(frozen=True)
class Scenario:
    """One bundled ViZDoom scenario.

    Attributes:
        config: stem of the ``.cfg`` under ``vizdoom.scenarios_path``.
        reward: what the scenario rewards (from its ``.cfg`` and ACS script).
        episode: how an episode ends.
        starts: start variants (name -> fixed ``(x, y)`` or None); empty for a single start.
    """

    config: str
    reward: str
    episode: str
    starts: dict[str, tuple[int, int] | None] = field(default_factory=dict)


#: Registered name -> scenario (the id is ``SEMI/<name>-VizDoom-AV-v0``).
SCENARIOS: dict[str, Scenario] = {
    "BasicAudio": Scenario(
        config="basic_audio",
        reward="-1 per tic (living reward), -5 per shot fired, +106 for killing the target",
        episode=(
            "the target (an invisible, immobile Cacodemon at a random place on the far wall that "
            "plays its sight sound in a loop, so it is found by ear) is killed, or 300 tics"
        ),
    ),
    "MyWayHome": Scenario(
        config="my_way_home",
        reward="+1 for reaching the green armour, -0.0001 per tic",
        episode="the armour is reached, or 2,100 tics",
        starts=MY_WAY_HOME_STARTS,
    ),
    "HealthGathering": Scenario(
        config="health_gathering",
        reward="+1 per tic alive, -100 on death (the acid floor drains health; medikits heal)",
        episode="the player dies, or 2,100 tics",
    ),
    "DefendTheCenter": Scenario(
        config="defend_the_center",
        reward="+1 per kill, -1 on death (monsters keep coming at the player in the middle)",
        episode="the player dies, or 2,100 tics",
    ),
    "DeadlyCorridor": Scenario(
        config="deadly_corridor",
        reward=(
            "the change of the player's x position (progress along the corridor), +1,000 for "
            "the armour at its end, -100 on death (the player takes double damage)"
        ),
        episode="the armour is reached, the player dies, or 2,100 tics",
    ),
}
