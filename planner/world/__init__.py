"""The world the UAVs fly in, as every package reads it: the scenario (its loader, schema and key table),
the terrain (the paper's formula and DEM rasters), WGS84 and the geoid, the wind forecast and the wind
triangle, the ISA atmosphere. Imports nothing of the planning, the missions or the flights."""
