# The renders as they are (Replica and HyperSim are renders too): exact depth, exact poses, one
# exposure, as generate.yaml's `sensor` holds them. The other files of this group add what a real
# RGB-D capture hands over.
