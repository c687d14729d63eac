"""The experiments that are more than one closed-loop run, one module per family: each has
its ``run(out, overrides, progress)`` function, its verdict and its headline, and is
registered in :mod:`forcer.organizer.registry` (by module and function name, imported when
run). A closed-loop experiment needs no module here: a scenario file and a registry entry.

- :mod:`~forcer.experiments.accuracy`: force-accuracy (Table 5.2)
- :mod:`~forcer.experiments.timing`: timing (Table 5.3 on this machine)
- :mod:`~forcer.experiments.sample_time`: sample-time (the shorter sample time, chapter 6)
- :mod:`~forcer.experiments.velocity_term`: velocity-term (the commanded-velocity term, 6.2)
- :mod:`~forcer.experiments.friction`: friction-id and friction-compensation (section 6.2)
- :mod:`~forcer.experiments.refuel`: refuel and refuel-elevation (the refuelling task)
- :mod:`~forcer.experiments.soak`: the hour-long soak of benchmarks/soak.py
"""
