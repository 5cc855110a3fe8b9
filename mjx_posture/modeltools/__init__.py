"""Offline tools that write the MJCF and check it against OpenSim.

Nothing in the runtime (model, muscle, contact, physics, env, the learners) imports this
package: they read the committed ``assets/gait14dof22musc.xml`` and
:mod:`mjx_posture.model_facts`. The tools depend on the runtime, never the other way.

- :mod:`.osim_kinematics`: OpenSim's kinematics of the model in NumPy, the exact
  reference (tests compare the MJCF against it).
- :mod:`.opensim_ref`: the real OpenSim (``validate`` extra, imported lazily).
"""
