"""Concrete models: the thesis's system and the audit of what the thesis printed."""
