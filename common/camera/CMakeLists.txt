# svbrdf_camera: to be filled by the module's owner
