"""Reading and writing coretray's files: HDF5 artifacts and CSV logs."""
