"""Published values of the four reproduced papers, one module per paper, each with citations.

Comparison targets for the reproductions and the tests -- never output. Numbers as printed
(magnitudes, and signs where given, in twipkit's conventions). Import the paper's module, e.g.
``from twipkit.studies.published import muhammad2013 as pub``:

- :mod:`~twipkit.studies.published.muhammad2013`: Muhammad et al. 2013 (multiple operating
  points model-based control);
- :mod:`~twipkit.studies.published.qparam2016`: the Q-parameterisation paper (2016);
- :mod:`~twipkit.studies.published.lee_kaist`: Lee, Kim and Kwak (KAIST);
- :mod:`~twipkit.studies.published.adaptive_pd`: the Arduino adaptive-PD robot.
"""
