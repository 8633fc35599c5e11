# svbrdf_render: to be filled by the module's owner
