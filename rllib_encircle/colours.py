"""The scene's colours, shared by the matplotlib renderer and the Foxglove scene (paper Fig. 6)."""

ROBOT_COLOUR = "#2ca02c"  # green
TARGET_COLOUR = "#d62728"  # red
OBSTACLE_COLOUR = "#000000"  # black
EDGE_COLOUR = "#1f77b4"  # blue communication edges
RHO_COLOUR = "#7f7f7f"  # the dashed rho circle
ARENA_COLOUR = "#000000"
LABEL_COLOUR = "#000000"
BACKGROUND = "#ffffff"
