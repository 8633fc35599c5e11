# svbrdf_eval: to be filled by the module's owner
