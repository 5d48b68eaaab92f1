"""The study plane's grid of cells and the robots' true reachable workspace."""
