<?xml version="1.0"?>
<!-- Written by flightsim/models/design.py. The trainer's motor: power design choice for this class (not a published aircraft). -->
<electric_engine name="trainer_motor">
  <power unit="WATTS">900.0</power>
</electric_engine>
