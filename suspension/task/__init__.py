"""The task layer: what the rover is asked to do and what it can sense of the world it does it in."""
