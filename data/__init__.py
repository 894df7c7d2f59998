"""Run records and datasets: the HDF5 format shared by gws-run, gws-collect and the training loaders."""
