"""The paper's evaluation of trained agents, and what it writes.

- :mod:`.trials`: the tests as a library (what each test is, running, summarising);
- :mod:`.agents`: where an evaluated agent comes from (runs, shipped files, the passive body);
- :mod:`.evaluate`: the command line (``python -m mjx_posture.evaluate``) over runs,
  shipped agents and controllers;
- :mod:`.plots` (figures), :mod:`.render` (videos), :mod:`.export` (OpenSim ``.mot``);
- :mod:`.pretrained`: the agents shipped inside the package.
"""
