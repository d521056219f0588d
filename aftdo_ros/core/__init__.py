"""See the package docstring of aftdo_ros for the layout."""
