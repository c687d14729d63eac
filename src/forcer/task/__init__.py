"""The task level above the coordinator (the thesis's organizer level): the refuelling task as
a table of phases that set targets and guards, let the coordinator run servo cycles until a
guard fires or a phase times out, and move on or abort safely. No simulator here: the guards
see what a real arm knows, the encoders (tool position) and the interface force F_int.

- :mod:`forcer.task.phases`: the phases as data (set point, guards, time limit, what follows).
- :mod:`forcer.task.laws`: what differs between the 2-DOF and the six-DOF law, one strategy
  per law.
- :mod:`forcer.task.refuel`: the task that runs the phases (its measurements and moves).
- :mod:`forcer.task.settings`: its settings, each with its unit, default and range.
- :mod:`forcer.task.port`: the port pose estimate; :mod:`forcer.task.arm`: the arm's calls the
  task makes, and the coordinator's Servo processor behind them.
"""
