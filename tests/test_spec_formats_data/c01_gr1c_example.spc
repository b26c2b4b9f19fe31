# A gr1c-style spec: a robot on four cells must visit cell 3 and cell 0 for ever, and stop
# when the environment raises its obstacle flag.
ENV: obs;
SYS: x [0,3];

ENVINIT: !obs;
ENVTRANS: [](obs -> !obs');
ENVGOAL: []<>(!obs);

SYSINIT: x=0;
SYSTRANS: [](obs' -> (x = 0 -> x' = 0) & (x = 1 -> x' = 1) & (x = 2 -> x' = 2) & (x = 3 -> x' = 3))
  & [](x = 0 -> x' <= 1)
  & [](x = 3 -> x' >= 2)
  & [](x = 1 -> x' != 3)
  & [](x = 2 -> x' != 0);
SYSGOAL: []<>(x = 3) & []<>(x = 0);
