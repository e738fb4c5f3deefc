# pytest registration added below
