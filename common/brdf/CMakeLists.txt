# svbrdf_brdf: to be filled by the module's owner
