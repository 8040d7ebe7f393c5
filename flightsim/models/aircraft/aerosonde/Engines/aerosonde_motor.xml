<?xml version="1.0"?>
<!-- Written by flightsim/models/design.py. The aerosonde's motor: Beard & McLain's propulsion supplement (McLain): CT(J), CQ(J) fits, 20 in propeller: the motor's full-throttle balance at 25 m/s. -->
<electric_engine name="aerosonde_motor">
  <power unit="WATTS">1150.0</power>
</electric_engine>
