"""Vehicle models: the truck in the pitch plane (axle scales) and in the road plane (braking)."""
