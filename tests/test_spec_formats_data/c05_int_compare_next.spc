# Integer comparisons on next values, on both players' variables.
ENV: load [0,4];
SYS: fan [0,2] alarm;

ENVINIT: load = 0;
ENVTRANS: [](load' <= 4) & [](load = 4 -> load' >= 3);
ENVGOAL: []<>(load < 2);

SYSINIT: fan = 0 & !alarm;
SYSTRANS: [](load' >= 3 -> fan' = 2)
  & [](load' = 0 -> fan' = 0)
  & [](alarm' <-> (load' > 3 & fan != 2));
SYSGOAL: []<>(!alarm) & []<>(fan != 1);
