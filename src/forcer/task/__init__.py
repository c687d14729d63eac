"""The task level above the coordinator (the thesis's organizer level): phase state machines
that set targets and guards, let the coordinator run servo cycles until a guard fires or a
phase times out, and move on or abort safely. No simulator here: the guards see what a real
arm knows, the encoders (tool position) and the interface force F_int.
"""
