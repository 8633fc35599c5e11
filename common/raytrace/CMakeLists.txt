# svbrdf_raytrace: to be filled by the module's owner
