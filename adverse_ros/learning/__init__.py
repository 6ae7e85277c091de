"""What learns from the world: expert demonstrations, their datasets, and network training.

It sits above both ``world`` and ``drivers`` (it drives the expert in the world and trains
the drivers' networks); neither of those imports it.
"""
