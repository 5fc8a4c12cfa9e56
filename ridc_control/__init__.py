"""ridc_control: robust adaptive inverse dynamics control of robot manipulators (ROS 2 Jazzy).

ROS-free core (imports numpy and scipy only): :mod:`.fuzzy`, :mod:`.hinf`, :mod:`.laws`,
:mod:`.trajectories`, :mod:`.metrics`, :mod:`.scenario`, :mod:`.simulation`, :mod:`.bag`,
:mod:`.analyze`. Nodes and tools: :mod:`.controller_node`, :mod:`.trajectory_node`,
:mod:`.recorder_node`, :mod:`.experiment`, :mod:`.base_node`. The simulated arm is in ``ridc_sim``.
"""
