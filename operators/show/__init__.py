"""Showing a bake: the current light, the viewport draw handler, PRT material copies for renders,
glossy display streams and the World's rotation kept in step."""
