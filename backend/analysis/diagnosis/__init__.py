"""Sim-to-real gap diagnosis (issue 7): where a nominal model departs from a measured log, which
catalog effect explains it, and how far the held-out error shrinks once it is added."""

from .engine import diagnose

__all__ = ["diagnose"]
