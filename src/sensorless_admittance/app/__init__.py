"""The application around the library: scenarios, summaries, plots, outputs, the command line.

``import sensorless_admittance`` does not load this subpackage (nor matplotlib
or meshcat); the examples and the ``sensorless-admittance`` command do.
"""
