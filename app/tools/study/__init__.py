"""Operator trials end to end: plans, counterbalanced schedules, questionnaires, virtual participants, report."""
