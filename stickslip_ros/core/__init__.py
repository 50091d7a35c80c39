"""
The physics core: the paper's model, friction laws, drive and the exact hybrid integrator.

No ROS and no I/O in here: everything is plain Python and numpy, tested with plain pytest.
"""
