"""Taichi kernels of space-ti: state, sensing, pheromones, frontier BFS, neighbours, control, physics."""
