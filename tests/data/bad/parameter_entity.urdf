<?xml version="1.0"?>
<!DOCTYPE robot [ <!ENTITY % ext SYSTEM "file:///etc/passwd"> %ext; ]>
<robot name="x"><link name="a"/></robot>
