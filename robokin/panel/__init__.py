"""``robokin panel``: the arm in a browser (viser) — live 3D from its DH frames, jog, a target with an IK
ghost, motions, registers — on a real or simulated bus. See :class:`robokin.panel.server.Panel`."""

from robokin.panel.server import Panel, is_loopback

__all__ = ["Panel", "is_loopback"]
