# svbrdf_mesh: to be filled by the module's owner
