"""Faults: the schedule, the injectors (radio, GNSS, processes, transport) and the run checker."""
