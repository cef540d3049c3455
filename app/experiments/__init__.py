"""The study's evaluation protocols: perturbation, touch sensitivity, slip resistance.

One module per protocol; ``trials`` (seeds, running trials on workers),
``search`` (the perturbation test's mass search), ``report`` (files and
tables) and ``progress`` are shared.
"""
