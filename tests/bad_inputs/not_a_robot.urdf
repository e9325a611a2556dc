<?xml version="1.0"?>
<!-- Well-formed XML whose root element is not <robot>. -->
<sdf version="1.6"><model name="m"><link name="base"/></model></sdf>
