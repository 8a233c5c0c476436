"""Pictures of runs that move: animations (MP4 or GIF) and a self-contained interactive 3-D viewer page."""
