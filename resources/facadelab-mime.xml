<?xml version="1.0" encoding="UTF-8"?>
<!-- The MIME type of facadelab projects, named by facadelab.desktop's MimeType= line and
     installed to share/mime/packages (shared-mime-info). -->
<mime-info xmlns="http://www.freedesktop.org/standards/shared-mime-info">
  <mime-type type="application/x-facadelab">
    <comment>facadelab project</comment>
    <sub-class-of type="application/json"/>
    <glob pattern="*.facadelab"/>
    <icon name="facadelab"/>
  </mime-type>
</mime-info>
