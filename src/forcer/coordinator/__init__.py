"""The coordinator: the Servo processor (IMPSER2) and the Parallel processor (CIMPG2VAX),
their clock, history buffers and safety stops."""
