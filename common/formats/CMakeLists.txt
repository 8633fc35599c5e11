# svbrdf_formats: to be filled by the module's owner
