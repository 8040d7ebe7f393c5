<?xml version="1.0"?>
<!-- Written by flightsim/models/design.py. The sprinter's motor: power design choice for this class (not a published aircraft). -->
<electric_engine name="sprinter_motor">
  <power unit="WATTS">4500.0</power>
</electric_engine>
