"""The floating WUJI hand's motion library (and, to come, the hand-tracking teacher's task)."""
