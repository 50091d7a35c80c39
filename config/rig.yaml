# Placeholder written with the package skeleton so that the colcon and venv routes can be tested;
# the rig node's real default parameters replace it (see issue 3).
rig:
  ros__parameters: {}
