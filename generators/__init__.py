"""Labeled data from SAPIEN / ManiSkill simulation (`generators` CLI). Imports the core, never the reverse."""
