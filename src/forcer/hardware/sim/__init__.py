"""The MuJoCo plant behind the arm interface: MJCF generated from the model's parameter set,
friction, the F/T site feeding the JR3 model, encoders, and the test scenes."""
