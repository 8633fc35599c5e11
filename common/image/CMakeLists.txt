# svbrdf_image: to be filled by the module's owner
