<robot name="r"><link name="base"></robot>
