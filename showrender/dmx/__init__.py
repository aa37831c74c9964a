"""The physical model of a fixture: DMX values <-> beam parameters.

``model`` composes multi-byte values, finds the capability of a DMX value and
puts the rest together in :class:`FixtureModel`; ``channels`` lists a mode's
channels and splits a footprint into channel groups classified for fading; ``color`` turns profile
colours into linear RGB, ``mounting`` turns pan/tilt into world directions (and
back, for ``aim``), ``output`` gives candela from flux and beam angle.
Imports only :mod:`showrender.model`: no file access and no torch here.
"""
