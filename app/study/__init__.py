"""The study: its config, page sequence, assignment, entry and the participant's state machine."""
