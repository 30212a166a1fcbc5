"""The one rule by which a name the harness did not choose becomes a file or folder name: phong.names
(the renderer's exporters need it too), under the name the harness's modules import it by."""
from phong.names import LONGEST, folder_name, is_folder_name, is_relative_path, slug

__all__ = ["LONGEST", "slug", "folder_name", "is_folder_name", "is_relative_path"]
