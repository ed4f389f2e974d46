"""Offline module tools, no Ray: module dirs (build, write), cloning the scripted controller (imitation,
DAgger) and giving a module more actions (widen)."""
