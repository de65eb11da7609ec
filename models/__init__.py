"""Physics of the seat-occupant vibration FMUs (occupant, body FE, foam, seat, vehicle, reduction)."""
