"""The motion models every planner shares: flight paths of lines and rounded corners
(:mod:`.flightpath`), their time-optimal speed profiles (:mod:`.topp`), flights as degree-7
polynomial pieces (:mod:`.flight`), the smooth (C3) flight averaged from them (:mod:`.smooth`),
the line-and-arc curves of fixed-speed drones (:mod:`.dubins`), and the least time at top
speed (:mod:`.at_speed`)."""
