"""Mechanism families: each says where its bodies are and what its loop closures are.

The contract is :class:`~srspm_ctrl.mechanisms.base.MechanismFamily` (what a plug-in provides)
and :class:`~srspm_ctrl.mechanisms.base.Mechanism` (what it builds); shared pieces of six-legged
manipulators are in :mod:`~srspm_ctrl.mechanisms.hexapod`. The shipped families are ``ups``
(6-UPS Stewart platform), ``rss`` (6-RSS) and ``pus`` (6-PUS); others register through
:mod:`srspm_ctrl.plugins`.
"""

from ..plugins import mechanisms as registry
from .attachments import leg_attachments
from .base import Body, Limit, Mechanism, MechanismFamily

__all__ = ["Body", "Limit", "Mechanism", "MechanismFamily", "get_mechanism", "leg_attachments"]


def get_mechanism(name):
    """The registered :class:`MechanismFamily` named ``name`` (``ups``, ``rss``, ``pus``, or a plug-in)."""
    return registry.get(name)
